"""The ``local_phong`` Mitsuba integrator: the classic local illumination model in Dr.Jit.

Mitsuba supplies camera rays, visibility (``scene.ray_intersect(..., coherent=True)``) and the
film; everything that is illumination or shading is localshade's own code
(:mod:`~localshade.local.lights`, :mod:`~localshade.local.illumination`, :mod:`~localshade.local.shading`),
reading the local scene description built once per render by
:mod:`~localshade.local.scene_import`.  It never calls ``bsdf.eval`` or ``emitter.sample_direction``.

.. list-table:: Parameters
   :header-rows: 1

   * - name
     - type
     - meaning (default)
   * - ``model``
     - string
     - preset ``textbook`` or ``physical`` (``physical``)
   * - any :class:`~localshade.local.config.LocalModel` field
     - string
     - override, e.g. ``shading="gouraud"``, ``attenuation="1,0.1,0.01"``, ``shadows="true"``
   * - ``unsupported``
     - string
     - ``error`` (refuse BSDFs without a Phong equivalent) or ``mask`` (render them black and
       mark them in ``mask.Y``) (``error``)
   * - ``per_light``
     - boolean
     - write one ``light_<id>.R/G/B`` layer per light (``false``)
   * - ``bypass_film``
     - boolean
     - at 1 spp with a box filter, write the developed image straight from the sampling kernel
       instead of through the film's image block (``false``; :func:`~localshade.local.render.make_local_integrator`
       turns it on).  The result is bit-identical to Mitsuba's film at 1 spp, denormals aside (written
       as 0 by both of localshade's paths: :func:`~localshade.local.render.flush_denormals`) (every pixel receives
       one sample of weight 1, so the film computes ``(0 + v) / 1``); it skips one atomic add per
       channel per sample, the clearing of the film storage and the develop pass, which for the
       23+ channels of a local render cost more than the shading.  The film's own storage is
       left empty, so ``film.bitmap()`` / ``film.write()`` show nothing: leave it off when a
       caller (e.g. the ``mitsuba`` executable) writes the film instead of using the returned
       tensor.  Other spp, filters and films always go through the film
       (:mod:`~localshade.local.film_bypass`).
   * - ``light_loop``
     - string
     - how the direct stage visits the lights: ``loop`` (one symbolic loop over light arrays,
       :mod:`~localshade.local.light_loop`: the kernel and its compile time do not depend on the
       light count, and a new light set compiles nothing), ``unrolled`` (one copy of the light
       code per light: faster to run for a few lights) or ``auto``: unrolled up to
       :data:`UNROLL_MAX_LIGHTS` lights, the loop above (``auto``).  Both give the same pixels;
       projector spots are always unrolled (their textures are objects, not data).

Output (per sample, averaged by the film's box filter):  beauty radiance
:math:`L = \\tfrac1π[K_a I_a + \\sum_l V_l I'_l (K_d (N·L)^+ + K_s s_l)] + L_e`, where
:math:`V_l` is visibility (1 unless ``shadows``) and :math:`L_e` emitted radiance seen directly
(environment background, area lights); AOVs ``ambient``, ``diffuse``, ``specular``,
``emission`` (they sum to the beauty), ``albedo``, ``N``, ``P``, ``depth``, ``mask``.

Scene example::

    <integrator type="local_phong">
        <string name="model" value="textbook"/>
        <string name="shading" value="gouraud"/>
    </integrator>

Stages of :meth:`LocalPhongIntegrator.sample` (one method each, Mitsuba-style): *material*
(Kd, Ks, n of the hit shape; textured ones evaluated per hit), *facing*, *emission*,
*ambient*, *direct lights* (one ``(source, diffuse, specular)`` triple per light), *AOVs*.

Facing: a one-sided material is black from behind, a two-sided one is shaded with the flipped
normal.  Front means :math:`N·V > 0` for the normal the model shades with: under Phong shading
the interpolated shading normal (Mitsuba's own ``si.sh_frame.n`` with the file's normals, the
local interpolation under ``interpolation=affine`` or recomputed ``vertex_normals``, so facing
and shading never use two different normals); under flat and Gouraud shading the geometric
normal ``si.n`` (a rasteriser's winding test).  This is Mitsuba's rule for its BSDFs, which
test ``cos θ`` of the *shading* frame (``Frame3f::cos_theta(si.wi)``): a triangle whose
geometric normal faces the viewer but whose shading normal does not is black in both
renderers (tested in ``tests/test_scene_features.py``).

Deliberately not done: interreflection, transmission, normal maps.
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass

from localshade import runtime

runtime.init()  # Mitsuba types below need the variant set (and libLLVM found) first

import drjit as dr  # noqa: E402
import mitsuba as mi  # noqa: E402

from localshade.local import config, constants, film_bypass
from localshade.local.config import LocalModel
from localshade.local.constants import opaque
from localshade.local.description import LocalScene
from localshade.local.light_loop import light_loop, pack_lights
from localshade.local.shading import eval_points, light_terms, orient

INV_PI = 1.0 / math.pi
#: ``light_loop = "auto"`` unrolls up to this many lights.  Measured at 1024², 1 spp, 100k
#: triangles (2-core VM): the loop renders 2–2.6× slower than the unrolled stage (every light's
#: values are per-lane loads, every kind's branches are evaluated), while its compile time stays
#: flat (≈ 90–150 ms for 1…1024 lights) and the unrolled one grows (16 lights: 159 ms, 64: 605 ms).
#: At 16 lights a cold render costs the same both ways (207 vs 208 ms) and a warm one 39 vs 94 ms;
#: at 64 the loop's cold render wins (429 vs 720 ms)
UNROLL_MAX_LIGHTS = 16
BASE_AOVS = ["ambient.R", "ambient.G", "ambient.B", "diffuse.R", "diffuse.G", "diffuse.B",
             "specular.R", "specular.G", "specular.B", "emission.R", "emission.G", "emission.B",
             "albedo.R", "albedo.G", "albedo.B", "N.X", "N.Y", "N.Z", "P.X", "P.Y", "P.Z",
             "depth.Z", "mask.Y"]


def light_layer_name(source: str) -> str:
    """EXR layer name for one light's contribution: ``light_<id>`` with safe characters."""
    return "light_" + (re.sub(r"[^A-Za-z0-9_-]", "_", source) or "unnamed")


class LocalPhongIntegrator(mi.SamplingIntegrator):
    __doc__ = __doc__

    def __init__(self, props=None):
        props = props if props is not None else mi.Properties()
        super().__init__(props)
        name = props.get("model", "physical")
        overrides = {}
        for key in props.keys():
            if key in ("model", "unsupported", "per_light", "hide_emitters", "max_depth", "bypass_film", "light_loop"):
                continue
            overrides[key] = props.get(key)
        self.model: LocalModel = config.apply_overrides(config.preset(name), overrides)
        self.unsupported = props.get("unsupported", "error")
        self.per_light = bool(props.get("per_light", False))
        self.hide = bool(props.get("hide_emitters", False))
        self.bypass_film = bool(props.get("bypass_film", False))
        self.light_loop = str(props.get("light_loop", "auto"))
        if self.light_loop not in ("auto", "loop", "unrolled"):
            raise ValueError(f"local_phong: light_loop must be 'auto', 'loop' or 'unrolled', got '{self.light_loop}'")
        self.desc: LocalScene | None = None
        self._prepared_for = None
        self.label = "<scene>"
        self._nonfinite = None          # device counter of non-finite samples (film path)
        self._primary = None            # per-pixel primary-visibility buffers (collect_primary)
        self._pass_spp = 1

    # ---- configuration ----------------------------------------------------------------
    def configure(self, model: LocalModel, *, per_light=None, unsupported=None, label=None):
        """Set the model from Python (instead of plugin properties)."""
        self.model = model
        if per_light is not None:
            self.per_light = per_light
        if unsupported is not None:
            self.unsupported = unsupported
        if label is not None:
            self.label = label
        self.desc = None
        self._prepared_for = None
        return self

    def prepare(self, scene, sensor, loaded=None):
        """Build the local scene description (once per scene)."""
        from localshade.local.scene_import import import_scene
        from localshade.scene.loading import LoadedScene
        if self.desc is not None and self._prepared_for is scene:
            return self.desc
        if loaded is None:
            loaded = LoadedScene(scene=scene, sensor=sensor, path=None, label=self.label, spp=0,
                                 resolution=tuple(sensor.film().crop_size()), sha256="")
        self.desc = import_scene(loaded, self.model, unsupported=self.unsupported)
        self._build_tables()
        self._prepared_for = scene
        return self.desc

    def _build_tables(self):
        """Per-material tables, indexed by shape: ``kd_table``, ``ks_table`` (``mi.Color3f``),
        ``exponent_table`` (``mi.Float``).  Public on purpose: replacing them renders the scene
        with other material values (:mod:`localshade.fit` differentiates through them)."""
        d = self.desc
        mats = d.materials
        self.kd_table = mi.Color3f([m.kd[0] for m in mats], [m.kd[1] for m in mats], [m.kd[2] for m in mats])
        self.ks_table = mi.Color3f([m.ks[0] for m in mats], [m.ks[1] for m in mats], [m.ks[2] for m in mats])
        self.exponent_table = mi.Float([m.exponent for m in mats])
        self._two = mi.Bool([m.two_sided for m in mats])
        self._ok = mi.Bool([m.supported for m in mats])
        self._is_mesh = mi.Bool([s.is_mesh for s in d.shapes])
        self._textured = [(i, m.kd_texture) for i, m in enumerate(mats) if m.kd_texture is not None]
        self._ks_textured = [(i, m.ks_texture) for i, m in enumerate(mats) if m.ks_texture is not None]
        self._n_textured = [(i, m.exponent_texture) for i, m in enumerate(mats) if m.exponent_texture is not None]
        self._sources = list(dict.fromkeys(l.source for l in d.lights))
        # lights as data (one symbolic loop, no recompilation for a new light set), except for
        # projector spots, whose textures are objects the unrolled stage evaluates light by light
        loop = self.light_loop == "loop" or (self.light_loop == "auto" and len(d.lights) > UNROLL_MAX_LIGHTS)
        self._packed = (pack_lights(d.lights, sources=self._sources)
                        if loop and d.lights and all(l.texture is None for l in d.lights) else None)

    def light_layers(self) -> list[str]:
        return [light_layer_name(s) for s in self._sources] if self.per_light and self.desc else []

    def aov_names(self):
        names = list(BASE_AOVS)
        for layer in self.light_layers():
            names += [f"{layer}.R", f"{layer}.G", f"{layer}.B"]
        return names

    def render(self, scene, sensor=0, seed=0, spp=0, develop=True, evaluate=True):
        s = sensor if isinstance(sensor, mi.Sensor) else scene.sensors()[int(sensor)]
        self.prepare(scene, s)
        if not (self.bypass_film and develop and film_bypass.applies(s, spp)):
            if self._nonfinite is None:
                self._nonfinite = dr.zeros(mi.UInt32, 1)
            self._pass_spp = int(spp) if spp else int(s.sampler().sample_count())
            return super().render(scene, sensor, seed, spp, develop, evaluate)
        channels = film_bypass.developed_channels(self, scene, s, seed)
        width, height = (int(x) for x in s.film().crop_size())
        image = dr.empty(mi.Float, width * height * len(channels))
        dr.scatter(image, mi.ArrayXf(channels), dr.arange(mi.UInt32, width * height))  # interleaved
        result = mi.TensorXf(image, (height, width, len(channels)))
        if evaluate:
            dr.eval(result)
            dr.sync_thread()
        return result

    def render_channels(self, scene, sensor=0, seed=0, spp=0, post=None):
        """Render one sample per pixel; return the developed film channels as planar arrays.

        The channels are those of :meth:`render`'s tensor (``R, G, B, [A]``, then
        :meth:`aov_names`), each a row-major ``mi.Float`` of ``width × height`` values, evaluated,
        bit-identical to ``render(...)[..., k]``.  Returns ``None`` where the film bypass does not
        apply (spp > 1, another filter or film; see ``bypass_film``): then call :meth:`render`.
        A caller that wants one array per channel (a Frame) saves the transposition of the
        interleaved tensor, which at 1024² costs more than the render.

        ``post``, when given, maps that list of (still unevaluated) channels to what is returned
        instead, any Dr.Jit pytree (e.g. a dict of channels, some dropped or replaced): whatever it
        computes from the channels is evaluated with them, in the render kernel
        (:func:`localshade.local.render.render_frame` derives the compositing ``A``/``Z`` and its
        checks there).
        """
        s = sensor if isinstance(sensor, mi.Sensor) else scene.sensors()[int(sensor)]
        self.prepare(scene, s)
        if not film_bypass.applies(s, spp):
            return None
        channels = film_bypass.developed_channels(self, scene, s, seed)
        if post is not None:
            channels = post(channels)
        dr.eval(channels)
        dr.sync_thread()
        return channels

    def take_nonfinite_count(self) -> int:
        """Samples whose radiance was inf/NaN in the film renders since the last call (then 0).

        Mitsuba's film drops such samples without a word (a pixel of them develops to 0), so an
        overflowing setting would give a black image at more than 1 spp; the count lets
        :func:`~localshade.local.render.render_frame` refuse the render instead.  (The 1-spp
        bypass checks its planes directly.)
        """
        if self._nonfinite is None:
            return 0
        n = int(self._nonfinite[0])
        self._nonfinite = None
        return n

    def collect_primary(self, npix: int, cam_z_row) -> None:
        """From the next film renders on, keep each pixel's primary-visibility statistics.

        Per pixel of the film's crop window, over every sample of every pass until
        :meth:`take_primary`: the number of samples that hit a surface, the nearest camera-space
        z of those hits (``cam_z_row`` = row 2 of world→camera applied to ``o + t·d``) and their
        summed ray length ``t`` (float64), reduced by atomics in the render kernel itself.  The
        sample of lane ``i`` belongs to pixel ``i // spp``, as ``SamplingIntegrator::render``
        lays out a wavefront.  These are the values :func:`localshade.local.primary.primary_samples`
        gets by tracing the camera samples again (``docs/exr-layers.md``: ``A``, ``Z``).
        """
        self._primary = (dr.zeros(mi.UInt32, npix), dr.full(mi.Float, float("inf"), npix),
                         dr.zeros(mi.Float64, npix), [opaque(mi.Float, float(x)) for x in cam_z_row])

    def take_primary(self):
        """``(hits, z_near, t_sum)`` NumPy arrays (uint32, float32, float64; one value per pixel)
        of the renders since :meth:`collect_primary`, and stop collecting; None if not collecting."""
        import numpy as np
        if self._primary is None:
            return None
        hits, z_near, t_sum, _ = self._primary
        self._primary = None
        dr.eval(hits, z_near, t_sum)
        return np.array(hits), np.array(z_near), np.array(t_sum)

    def _record_primary(self, si, ray, hit) -> None:
        from localshade.local.primary import camera_z
        hits, z_near, t_sum, row = self._primary
        pixel = film_bypass.wavefront_pixel(dr.width(hit), self._pass_spp)
        p = ray(si.t)
        z = camera_z(p.x, p.y, p.z, row)
        dr.scatter_reduce(dr.ReduceOp.Add, hits, mi.UInt32(1), pixel, hit)
        dr.scatter_reduce(dr.ReduceOp.Min, z_near, z, pixel, hit)
        dr.scatter_reduce(dr.ReduceOp.Add, t_sum, mi.Float64(si.t), pixel, hit)

    # Kept for callers of the former private name (tests, benchmarks).
    _film_bypass_applies = staticmethod(film_bypass.applies)

    # ---- per-sample evaluation, in stages ------------------------------------------------
    def sample(self, scene, sampler, ray, medium=None, active=True):
        constants.new_kernel()       # a new kernel: each opaque input is its own array
        model = self.model
        active = mi.Bool(active)
        si = scene.ray_intersect(ray, ray_flags=mi.RayFlags.All, coherent=True, active=active)
        hit = active & si.is_valid()
        if self._primary is not None:
            self._record_primary(si, ray, hit)
        mat = self._material(si, hit)
        emission = self._emission(scene, si, hit)
        ambient, diffuse, specular = mi.Color3f(0.0), mi.Color3f(0.0), mi.Color3f(0.0)  # distinct: += is in place
        per_light = []
        flip = mi.Bool(False)
        if model.shading == "unlit":
            diffuse = dr.select(hit & mat.supported, mat.kd, 0.0)
        else:
            points = eval_points(model, self.desc, si, ray, mat.shape, mat.is_mesh, hit & mat.supported)
            front = self._facing(si, ray, points)
            lit = hit & mat.supported & (front | mat.two_sided)
            flip = ~front & mat.two_sided
            points = orient(points, flip)
            ambient = self._ambient(mat, lit)
            direct = self._direct_lights(scene, si, points, mat, lit)
            diffuse, specular, per_light = direct.diffuse, direct.specular, direct.per_source
        L = ambient + diffuse + specular + emission
        if self._nonfinite is not None:          # what the film would silently drop: count it
            bad = active & ~(dr.isfinite(L[0]) & dr.isfinite(L[1]) & dr.isfinite(L[2]))
            dr.scatter_reduce(dr.ReduceOp.Add, self._nonfinite, mi.UInt32(1), mi.UInt32(0), bad)
        aovs = self._aovs(si, hit, mat, flip, ambient, diffuse, specular, emission, per_light)
        # alpha as Mitsuba's direct integrator: hits, and every ray when an environment shows
        valid = hit | (scene.environment() is not None and not self.hide)
        return mi.Spectrum(L), valid, aovs

    # ---- Material: the hit shape's Kd, Ks, n (tables, or textures evaluated per hit) ----
    def _material(self, si, hit) -> "Surface":
        desc = self.desc
        reg = dr.reinterpret_array(mi.UInt32, si.shape)
        shape = dr.gather(mi.UInt32, desc.shape_lookup, reg, hit)
        kd = dr.gather(mi.Color3f, self.kd_table, shape, hit)
        for i, bsdf in self._textured:
            m = hit & (shape == i)
            kd = dr.select(m, bsdf.eval_diffuse_reflectance(si, m), kd)
        ks = dr.gather(mi.Color3f, self.ks_table, shape, hit)
        for i, tex in self._ks_textured:
            m = hit & (shape == i)
            ks = dr.select(m, mi.Color3f(tex.eval(si, m)), ks)
        n_exp = dr.gather(mi.Float, self.exponent_table, shape, hit)
        for i, tex in self._n_textured:
            m = hit & (shape == i)
            n_exp = dr.select(m, mi.Float(tex.eval_1(si, m)), n_exp)
        return Surface(shape=shape, kd=kd, ks=ks, exponent=n_exp,
                       two_sided=dr.gather(mi.Bool, self._two, shape, hit),
                       supported=dr.gather(mi.Bool, self._ok, shape, hit),
                       is_mesh=dr.gather(mi.Bool, self._is_mesh, shape, hit))

    # ---- Facing: front or back, from the normal the model shades with (see the notes) ----
    def _facing(self, si, ray, points) -> mi.Bool:
        side_n = points[0].n if self.model.shading == "phong" else si.n
        return dr.dot(side_n, -ray.d) > 0.0

    # ---- Emission seen directly (environment background, area lights) ----
    def _emission(self, scene, si, hit) -> mi.Color3f:
        emission = mi.Color3f(0.0)
        if self.hide:
            return emission
        env = scene.environment()
        if env is not None:
            emission = dr.select(hit, emission, mi.Color3f(env.eval(si, ~hit)))
        # null emitter pointers return zero from a vectorised call
        return emission + dr.select(hit, mi.Color3f(si.emitter(scene, hit).eval(si, hit)), 0.0)

    # ---- Ambient: once per sample, not per light ----
    def _ambient(self, mat: "Surface", lit) -> mi.Color3f:
        model = self.model
        if model.ambient != "constant":
            return mi.Color3f(0.0)
        ia = opaque(mi.Color3f, self.desc.ambient) + model.ambient_intensity
        ka = mat.kd if model.ambient_ka == "diffuse" else mat.kd + mat.ks
        return dr.select(lit, INV_PI * ka * ia, 0.0)

    # ---- Direct lights: each light's diffuse and specular radiance (unrolled) ----
    def _direct_lights(self, scene, si, points, mat: "Surface", lit) -> "Direct":
        r"""The direct terms of every light: the radiance sums :math:`\tfrac1π \sum_l V_l K_d d_l`
        and :math:`\tfrac1π \sum_l V_l K_s s_l` (``mi.Color3f``), where :math:`d_l, s_l` are the
        illumination terms over the shading ``points`` (already oriented) and :math:`V_l` the
        shadow test from ``si`` (1 without ``shadows``), zero outside ``lit``; with ``per_light``,
        also each Mitsuba emitter's diffuse + specular (several stand-in points of one area
        emitter share it), in ``_sources`` order.  The intensity → radiance factor 1/π is
        ``docs/design.md`` §2.

        Lights are data (:func:`~localshade.local.light_loop.light_loop`: one symbolic loop over
        packed arrays, so the kernel and its compile time do not depend on the light count and a
        new light set compiles nothing), except with projector spots, whose textures are objects:
        then the lights are unrolled (:func:`~localshade.local.shading.light_terms`).  Both give the
        same sums to float precision (``tests/test_light_loop.py``).
        """
        if self._packed is not None:
            r = light_loop(points, self.model, self._packed, mat.exponent, kd=mat.kd, ks=mat.ks, lit=lit,
                           si=si, scene=scene, per_source=self.per_light)
            return Direct(r.diffuse, r.specular, r.per_source)
        desc, model = self.desc, self.model
        diffuse, specular = mi.Color3f(0.0), mi.Color3f(0.0)
        per_source = {src: mi.Color3f(0.0) for src in self._sources} if self.per_light else {}
        terms = light_terms(points, desc, mat.exponent, model)
        for light, (d_l, s_l) in zip(desc.lights, terms):
            vis = mi.Bool(lit)
            if model.shadows:
                if light.kind == "directional":
                    shadow_ray = si.spawn_ray(-opaque(mi.Vector3f, light.direction))
                else:
                    target = opaque(mi.Point3f, light.position)
                    shadow_ray = si.spawn_ray_to(target)
                    if light.radius > 0.0:  # stop at the spherical emitter's surface
                        shadow_ray.maxt *= dr.maximum(1.0 - light.radius / dr.norm(target - si.p), 0.0)
                vis &= ~scene.ray_test(shadow_ray, lit)
            c_d = dr.select(vis, INV_PI * mat.kd * d_l, 0.0)
            c_s = dr.select(vis, INV_PI * mat.ks * s_l, 0.0)
            diffuse, specular = diffuse + c_d, specular + c_s
            if per_source:
                per_source[light.source] = per_source[light.source] + c_d + c_s
        return Direct(diffuse, specular, list(per_source.values()))

    # ---- AOVs: the layers of the EXR contract (docs/design.md §4), then one per light ----
    def _aovs(self, si, hit, mat: "Surface", flip, ambient, diffuse, specular, emission, per_light) -> list:
        n_out = dr.select(hit, dr.select(flip, -si.sh_frame.n, si.sh_frame.n), 0.0)
        aovs = [*ambient, *diffuse, *specular, *emission, *dr.select(hit, mat.kd, 0.0), *n_out,
                *dr.select(hit, si.p, 0.0), dr.select(hit, si.t, 0.0),
                dr.select(hit & ~mat.supported, 1.0, 0.0)]
        if self.per_light:   # one light_<id> layer per source, in _sources order (zero when unlit)
            for acc in per_light or [mi.Color3f(0.0)] * len(self._sources):
                aovs += [*acc]
        return aovs


@dataclass
class Direct:
    """What the direct-lights stage returns: the diffuse and specular radiance sums over the lights,
    and with ``per_light`` each source's diffuse + specular (``_sources`` order)."""

    diffuse: mi.Color3f
    specular: mi.Color3f
    per_source: list


@dataclass
class Surface:
    """The material at each hit (stage ``_material``): index into ``desc.shapes``, Kd, Ks, n."""

    shape: mi.UInt32
    kd: mi.Color3f
    ks: mi.Color3f
    exponent: mi.Float
    two_sided: mi.Bool
    supported: mi.Bool
    is_mesh: mi.Bool
