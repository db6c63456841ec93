<?xml version="1.0" encoding="utf-8"?>
<!-- ambient_occlusion: "ambient light: a general level of brightness for a scene that is
     independent of the light positions or surface directions; Iamb = Ka·Ia".
     A sphere, a cube and a low box standing on a floor under a uniform sky — Mitsuba `constant`
     emitter of radiance 0.25 W/m²/sr (the local model's Ia = π·L) — plus one point key light.
     The local ambient term Ka·Ia/π lights every point equally; Mitsuba's `direct` integrates
     the sky over the visible hemisphere, so contact regions, the floor under the sphere and the
     cube's foot are darker (ambient occlusion), and the upward faces brighter than the sides.
     With  integrator=path  the reference adds the interreflection between floor and objects.
     (The sky is not a delta light: the reference has sampling noise; compare at high spp or
     against the noise floor of two reference seeds.)
     Parameters: $sky, $res, $spp. -->
<scene version="3.0.0">
    <default name="sky" value="0.25"/>
    <default name="res" value="192"/>
    <default name="spp" value="16"/>

    <integrator type="direct"/>

    <sensor type="perspective" id="camera">
        <float name="fov" value="45"/>
        <transform name="to_world">
            <lookat origin="1.0, 3.5, 5.5" target="0, 0.4, 0" up="0, 1, 0"/>
        </transform>
        <sampler type="stratified">
            <integer name="sample_count" value="$spp"/>
        </sampler>
        <film type="hdrfilm">
            <integer name="width" value="$res"/>
            <integer name="height" value="$res"/>
            <rfilter type="box"/>
        </film>
    </sensor>

    <!-- floor y = 0, x, z ∈ [-3, 3], 8×8 quads -->
    <shape type="ply" id="floor">
        <string name="filename" value="meshes/plane_grid_8.ply"/>
        <transform name="to_world">
            <scale value="3"/>
            <rotate x="1" angle="-90"/>
        </transform>
        <bsdf type="diffuse" id="floor_white">
            <rgb name="reflectance" value="0.7"/>
        </bsdf>
    </shape>

    <!-- sphere of radius 0.6 on the floor -->
    <shape type="ply" id="ball">
        <string name="filename" value="meshes/uvsphere_64.ply"/>
        <transform name="to_world">
            <scale value="0.6"/>
            <translate x="-0.9" y="0.6" z="0.3"/>
        </transform>
        <bsdf type="diffuse" id="ball_orange">
            <rgb name="reflectance" value="0.8, 0.45, 0.2"/>
        </bsdf>
    </shape>

    <!-- cube of side 1, turned 30° about y, on the floor -->
    <shape type="ply" id="cube">
        <string name="filename" value="meshes/cube.ply"/>
        <transform name="to_world">
            <scale value="0.5"/>
            <rotate y="1" angle="30"/>
            <translate x="0.8" y="0.5" z="-0.3"/>
        </transform>
        <bsdf type="diffuse" id="cube_blue">
            <rgb name="reflectance" value="0.25, 0.4, 0.75"/>
        </bsdf>
    </shape>

    <!-- a low slab 1.6 × 0.2 × 0.5 in front, against the cube's corner -->
    <shape type="ply" id="slab">
        <string name="filename" value="meshes/cube.ply"/>
        <transform name="to_world">
            <scale x="0.8" y="0.1" z="0.25"/>
            <translate x="0.3" y="0.1" z="0.75"/>
        </transform>
        <bsdf type="diffuse" id="slab_grey">
            <rgb name="reflectance" value="0.6"/>
        </bsdf>
    </shape>

    <!-- uniform sky: radiance in W/m²/sr (seen as the background too) -->
    <emitter type="constant" id="sky">
        <rgb name="radiance" value="$sky"/>
    </emitter>

    <!-- key light up-right; intensity in W/sr -->
    <emitter type="point" id="key">
        <point name="position" x="2.5" y="4.0" z="2.0"/>
        <rgb name="intensity" value="25.0"/>
    </emitter>
</scene>
