<?xml version="1.0" encoding="utf-8"?>
<!-- coloured_lights: "multiple light sources: repeat the diffuse and specular calculations for
     each light source, add the components from all light sources; the ambient term contributes
     only once".
     A white plastic sphere on a white floor under three point lights of pure red, green and
     blue, 120° apart around it and 2.5 units up.  Where all three reach the surface it is white;
     each highlight takes its light's colour.  The reference (and the local model with
     shadows=true) casts three coloured shadows (cyan, magenta, yellow where one light is blocked);
     the local model without shadows has none.  Mitsuba `direct` picks one emitter per sample;
     `localshade reference` renders the three delta lights one at a time and sums them, which
     is deterministic (per-light layers light_red, light_green, light_blue).
     Parameters: $res, $spp. -->
<scene version="3.0.0">
    <default name="res" value="192"/>
    <default name="spp" value="16"/>

    <integrator type="direct"/>

    <sensor type="perspective" id="camera">
        <float name="fov" value="45"/>
        <transform name="to_world">
            <lookat origin="0, 4.0, 5.0" target="0, 0.3, 0" up="0, 1, 0"/>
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

    <!-- floor y = 0, x, z ∈ [-3, 3], 8×8 quads -->
    <shape type="ply" id="floor">
        <string name="filename" value="meshes/plane_grid_8.ply"/>
        <transform name="to_world">
            <scale value="3"/>
            <rotate x="1" angle="-90"/>
        </transform>
        <bsdf type="diffuse" id="floor_white">
            <rgb name="reflectance" value="0.75"/>
        </bsdf>
    </shape>

    <!-- white plastic sphere of radius 0.7 on the floor -->
    <shape type="ply" id="ball">
        <string name="filename" value="meshes/uvsphere_64.ply"/>
        <transform name="to_world">
            <scale value="0.7"/>
            <translate x="0" y="0.7" z="0"/>
        </transform>
        <bsdf type="phong" id="ball_white">
            <rgb name="diffuse_reflectance" value="0.65, 0.65, 0.65"/>
            <rgb name="specular_reflectance" value="0.3, 0.3, 0.3"/>
            <float name="exponent" value="80"/>
        </bsdf>
    </shape>

    <!-- three point lights at 2 units from the axis, 2.5 up, azimuths 90°, 210°, 330°;
         intensities in W/sr, one colour channel each -->
    <emitter type="point" id="red">
        <point name="position" x="0.0" y="2.5" z="2.0"/>
        <rgb name="intensity" value="12.0, 0.0, 0.0"/>
    </emitter>
    <emitter type="point" id="green">
        <point name="position" x="-1.7321" y="2.5" z="-1.0"/>
        <rgb name="intensity" value="0.0, 12.0, 0.0"/>
    </emitter>
    <emitter type="point" id="blue">
        <point name="position" x="1.7321" y="2.5" z="-1.0"/>
        <rgb name="intensity" value="0.0, 0.0, 12.0"/>
    </emitter>
</scene>
