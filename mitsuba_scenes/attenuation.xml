<?xml version="1.0" encoding="utf-8"?>
<!-- attenuation: "light source attenuation: I'L = IL · fatt(d), fatt = max(1/(c1 + c2·d + c3·d²), 1)
     (Foley's min), c1, c2, c3 user defined constants associated with each light source".
     Five equal white spheres (radius 0.35, meshes/uvsphere_32.ply) whose centres are 1, 2, 3, 4
     and 5 units from one point light (all at height 0.35 above a grey floor, on a fan so none
     shadows another).  Mitsuba's point light falls off as 1/d²; the local model's constants
     are set per light with set attenuation.lamp=c1,c2,c3 (or attenuation=c1,c2,c3 for all):
       0,0,1      inverse square clamped at 1 (the textbook preset's default; = physical for d >= 1)
       1,0,0      no attenuation (fatt = 1)
       1,0.5,0    linear falloff
       1,0.22,0.2 a smooth quadratic (OpenGL-style; fatt(1) = 0.7, fatt(5) = 0.13)
       physical   1/d², no clamp
     Parameters: $res, $spp. -->
<scene version="3.0.0">
    <default name="res" value="192"/>
    <default name="spp" value="16"/>

    <integrator type="direct"/>

    <sensor type="perspective" id="camera">
        <float name="fov" value="50"/>
        <transform name="to_world">
            <lookat origin="0.2, 6.5, 6.5" target="1.8, 0, 1.5" up="0, 1, 0"/>
        </transform>
        <!-- stratified without jitter: the sample positions do not depend on the seed, so two
             reference seeds differ only by float round-off (a deterministic noise floor) -->
        <sampler type="stratified">
            <integer name="sample_count" value="$spp"/>
            <boolean name="jitter" value="false"/>
        </sampler>
        <film type="hdrfilm">
            <integer name="width" value="$res"/>
            <integer name="height" value="$res"/>
            <rfilter type="box"/>
        </film>
    </sensor>

    <bsdf type="phong" id="ball_white">
        <rgb name="diffuse_reflectance" value="0.7, 0.7, 0.7"/>
        <rgb name="specular_reflectance" value="0.2, 0.2, 0.2"/>
        <float name="exponent" value="30"/>
    </bsdf>

    <!-- floor y = 0, x ∈ [-2, 6], z ∈ [-3.5, 4.5], 16×16 quads -->
    <shape type="ply" id="floor">
        <string name="filename" value="meshes/plane_grid_16.ply"/>
        <transform name="to_world">
            <scale value="4"/>
            <rotate x="1" angle="-90"/>
            <translate x="2" y="0" z="0.5"/>
        </transform>
        <bsdf type="diffuse" id="floor_grey">
            <rgb name="reflectance" value="0.5"/>
        </bsdf>
    </shape>

    <!-- sphere 1: centre 1 from the light -->
    <shape type="ply" id="ball_1">
        <string name="filename" value="meshes/uvsphere_32.ply"/>
        <transform name="to_world">
            <scale value="0.35"/>
            <translate x="0.5000" y="0.35" z="-0.8660"/>
        </transform>
        <ref id="ball_white"/>
    </shape>

    <!-- sphere 2: centre 2 from the light -->
    <shape type="ply" id="ball_2">
        <string name="filename" value="meshes/uvsphere_32.ply"/>
        <transform name="to_world">
            <scale value="0.35"/>
            <translate x="1.7321" y="0.35" z="-1.0000"/>
        </transform>
        <ref id="ball_white"/>
    </shape>

    <!-- sphere 3: centre 3 from the light -->
    <shape type="ply" id="ball_3">
        <string name="filename" value="meshes/uvsphere_32.ply"/>
        <transform name="to_world">
            <scale value="0.35"/>
            <translate x="3.0000" y="0.35" z="0.0000"/>
        </transform>
        <ref id="ball_white"/>
    </shape>

    <!-- sphere 4: centre 4 from the light -->
    <shape type="ply" id="ball_4">
        <string name="filename" value="meshes/uvsphere_32.ply"/>
        <transform name="to_world">
            <scale value="0.35"/>
            <translate x="3.4641" y="0.35" z="2.0000"/>
        </transform>
        <ref id="ball_white"/>
    </shape>

    <!-- sphere 5: centre 5 from the light -->
    <shape type="ply" id="ball_5">
        <string name="filename" value="meshes/uvsphere_32.ply"/>
        <transform name="to_world">
            <scale value="0.35"/>
            <translate x="2.5000" y="0.35" z="4.3301"/>
        </transform>
        <ref id="ball_white"/>
    </shape>

    <!-- the light, at the fan's centre; intensity in W/sr -->
    <emitter type="point" id="lamp">
        <point name="position" x="0" y="0.35" z="0"/>
        <rgb name="intensity" value="4.0"/>
    </emitter>
</scene>
