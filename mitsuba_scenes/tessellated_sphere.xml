<?xml version="1.0" encoding="utf-8"?>
<!-- tessellated_sphere: what a polygon mesh does to a smooth object.
     One UV-sphere mesh (smooth vertex normals = the exact sphere normals at the vertices) with a
     white-highlight plastic `phong` BSDF and one point light, at $segments = 8, 16, 32, 64, 128
     (meshes/uvsphere_$segments.ply; S segments in longitude, S/2 bands in latitude).  It shows:
       * the polygonal silhouette ("polygonal silhouette edge is always polygonal") at any shading;
       * flat shading: one illumination per facet, and Mach bands at the facet edges;
       * Gouraud shading: the small n = 100 highlight lands between vertices and is missed or
         smeared ("Gouraud shading does not properly handle specular highlights");
       * Phong shading: interpolated normals recover the highlight; "finer polygons can help";
       * "orientation dependence — small rotations cause problems": sweep $turn over one
         facet (0 … 360/segments degrees) and the Gouraud highlight comes and goes.
     Parameters: $segments, $turn, $exponent, $res, $spp. -->
<scene version="3.0.0">
    <default name="segments" value="16"/>
    <default name="turn" value="7"/>
    <default name="exponent" value="100"/>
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

    <!-- unit sphere at the origin, poles on ±y, turned $turn degrees about y (default 7: no
         meridian faces the camera) -->
    <shape type="ply" id="sphere">
        <string name="filename" value="meshes/uvsphere_$segments.ply"/>
        <transform name="to_world">
            <rotate y="1" angle="$turn"/>
        </transform>
        <bsdf type="phong" id="blue_plastic">
            <rgb name="diffuse_reflectance" value="0.15, 0.3, 0.65"/>
            <rgb name="specular_reflectance" value="0.3, 0.3, 0.3"/>
            <float name="exponent" value="$exponent"/>
        </bsdf>
    </shape>

    <!-- key: point light up-left-front; intensity in W/sr -->
    <emitter type="point" id="key">
        <point name="position" x="-2.0" y="2.5" z="4.0"/>
        <rgb name="intensity" value="50.0"/>
    </emitter>

    <!-- fill: a dim point light low right, so the whole silhouette is lit; intensity in W/sr -->
    <emitter type="point" id="fill">
        <point name="position" x="3.0" y="-1.5" z="3.0"/>
        <rgb name="intensity" value="8.0"/>
    </emitter>
</scene>
