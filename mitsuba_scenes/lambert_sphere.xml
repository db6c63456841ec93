<?xml version="1.0" encoding="utf-8"?>
<!-- lambert_sphere: the exact case of the seed's Lambert law.
     A smooth-normal mesh sphere (PLY, exact normals at the vertices) with a diffuse BSDF, lit
     by one point light.  With Kd = ρd the local Lambert term (1/π)·Kd·I·(N·L)/d² is Mitsuba's
     diffuse BSDF exactly, so the physical preset with shadows equals the `direct` reference
     to float precision (the exactness ladder ends "exact").
     Analytic variant: lambert_sphere_analytic.xml (Mitsuba `sphere`, exact normals everywhere).
     Parameters: $segments (8, 16, 32, 64, 128: meshes/uvsphere_$segments.ply), $albedo, $res, $spp. -->
<scene version="3.0.0">
    <default name="segments" value="64"/>
    <default name="albedo" value="0.8"/>
    <default name="res" value="128"/>
    <default name="spp" value="16"/>

    <integrator type="direct"/>

    <sensor type="perspective" id="camera">
        <float name="fov" value="35"/>
        <transform name="to_world">
            <lookat origin="0, 0, 4.5" target="0, 0, 0" up="0, 1, 0"/>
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

    <!-- unit sphere at the origin -->
    <shape type="ply" id="sphere">
        <string name="filename" value="meshes/uvsphere_$segments.ply"/>
        <bsdf type="diffuse" id="lambert">
            <rgb name="reflectance" value="$albedo"/>
        </bsdf>
    </shape>

    <!-- point light up-left-front; intensity in W/sr (radiant intensity per RGB channel) -->
    <emitter type="point" id="key">
        <point name="position" x="-2.0" y="2.0" z="4.0"/>
        <rgb name="intensity" value="50.0"/>
    </emitter>
</scene>
