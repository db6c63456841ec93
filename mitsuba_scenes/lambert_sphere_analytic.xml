<?xml version="1.0" encoding="utf-8"?>
<!-- lambert_sphere_analytic: the exact case of the seed's Lambert law, analytic variant.
     The same scene as lambert_sphere.xml with Mitsuba's analytic `sphere` instead of the PLY
     mesh: exact normals and an exact silhouette everywhere.  With Kd = ρd the local Lambert term
     (1/π)·Kd·I·(N·L)/d² is Mitsuba's diffuse BSDF exactly, so the ladder ends "exact".
     Flat and Gouraud shading need a triangle mesh: render with set tessellate=N (e.g. 32).
     Parameters: $albedo, $res, $spp. -->
<scene version="3.0.0">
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

    <!-- analytic unit sphere at the origin -->
    <shape type="sphere" id="sphere">
        <point name="center" x="0" y="0" z="0"/>
        <float name="radius" value="1"/>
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
