<?xml version="1.0" encoding="utf-8"?>
<!-- spot_cone_flaps: the seed's spot light — "cone: restrict the effects of the light using a
     cone with a generating angle δ" and "flap: confine the effects of the light to a designed
     range in x, y and z world coordinates".
     A spot light 3 units above a floor (y = 0), aimed straight down at a sphere standing on it:
     Mitsuba `spot` with cutoff_angle δ = 30° and beam_width 20° (half-angles; Mitsuba's falloff
     is linear in angle between them, set spot_falloff=cone is the seed's hard cone, warn a
     Warn cosᵖ lobe).  Flaps have no Mitsuba equivalent; they are local-model settings in world
     coordinates, planes (A,B,C,D) with light reaching P only where A·x + B·y + C·z + D >= 0:
       set 'flaps.spot=1,0,0,0.8;-1,0,0,0.8;0,0,-1,0.5'
     confines the light to the slab |x| <= 0.8 and z <= 0.5 (a rectangular cut out of the round
     pool and across the sphere).  Quote the value: ';' separates planes.
     Parameters: $cutoff, $beam, $res, $spp. -->
<scene version="3.0.0">
    <default name="cutoff" value="30"/>
    <default name="beam" value="20"/>
    <default name="res" value="192"/>
    <default name="spp" value="16"/>

    <integrator type="direct"/>

    <sensor type="perspective" id="camera">
        <float name="fov" value="50"/>
        <transform name="to_world">
            <lookat origin="0, 3.2, 4.2" target="0, 0, 0" up="0, 1, 0"/>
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
            <rgb name="reflectance" value="0.7"/>
        </bsdf>
    </shape>

    <!-- sphere of radius 0.5 resting on the floor, under the spot -->
    <shape type="ply" id="ball">
        <string name="filename" value="meshes/uvsphere_64.ply"/>
        <transform name="to_world">
            <scale value="0.5"/>
            <translate x="0.3" y="0.5" z="0.2"/>
        </transform>
        <bsdf type="phong" id="ball_plastic">
            <rgb name="diffuse_reflectance" value="0.2, 0.55, 0.2"/>
            <rgb name="specular_reflectance" value="0.3, 0.3, 0.3"/>
            <float name="exponent" value="60"/>
        </bsdf>
    </shape>

    <!-- spot light at (0, 3, 0) aimed down (+z of its frame → −y); intensity in W/sr on the axis -->
    <emitter type="spot" id="spot">
        <transform name="to_world">
            <lookat origin="0, 3, 0" target="0, 0, 0" up="0, 0, -1"/>
        </transform>
        <float name="cutoff_angle" value="$cutoff"/>
        <float name="beam_width" value="$beam"/>
        <rgb name="intensity" value="30.0"/>
    </emitter>
</scene>
